// The write half shared by the Stream and Subscribe reactors (gRPC callback API): poses from
// the hub are queued in a bounded drop-oldest buffer and written one at a time; Finish waits
// for the write in flight so the stream ends with every queued frame it could send and a
// status. The hub holds a small Sink that forwards to the reactor until the reactor is done.
#pragma once

#include <grpcpp/grpcpp.h>

#include <deque>
#include <memory>
#include <mutex>
#include <optional>

#include "fisherposer/v1/tracking.pb.h"
#include "server/edge/wire/proto_conversion.h"
#include "server/metrics/metrics_registry.h"
#include "server/publish/pose_hub.h"

namespace fisherposer::server {

class FinishableStream {
 public:
  virtual ~FinishableStream() = default;
  // Ends the stream with `status` after the write in flight (idempotent).
  virtual void RequestFinish(const grpc::Status& status) = 0;
};

template <typename Reactor>
class PoseStreamWriter : public Reactor, public FinishableStream {
 public:
  PoseStreamWriter(size_t capacity, Counter& dropped) : capacity_(capacity), dropped_(dropped) {}

  class Sink final : public PoseSink {
   public:
    explicit Sink(PoseStreamWriter* w) : writer_(w) {}
    void Deliver(const SharedPoseResult& pose) override {
      std::lock_guard<std::mutex> lock(mu_);
      if (writer_) writer_->Enqueue(pose);
    }
    void Detach() {
      std::lock_guard<std::mutex> lock(mu_);
      writer_ = nullptr;
    }

   private:
    std::mutex mu_;
    PoseStreamWriter* writer_;
  };

  void RequestFinish(const grpc::Status& status) override {
    std::lock_guard<std::recursive_mutex> lock(mu_);
    if (finish_requested_) return;
    finish_requested_ = true;
    pending_status_ = status;
    if (!writing_) DoFinish();
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::recursive_mutex> lock(mu_);
    writing_ = false;
    if (!ok) {  // the client went away: nothing more can be written
      queue_.clear();
      if (!finish_requested_) {
        finish_requested_ = true;
        pending_status_ = grpc::Status(grpc::StatusCode::CANCELLED, "write failed");
      }
    }
    if (!queue_.empty() && !finished_) {
      WriteNext();
      return;
    }
    if (finish_requested_) DoFinish();
  }

 protected:
  std::shared_ptr<Sink> sink() {
    if (!sink_) sink_ = std::make_shared<Sink>(this);
    return sink_;
  }
  // Call from OnDone before the reactor is deleted.
  void DetachSink() {
    if (sink_) sink_->Detach();
  }
  bool finish_requested() const {
    std::lock_guard<std::recursive_mutex> lock(mu_);
    return finish_requested_;
  }

 private:
  void Enqueue(const SharedPoseResult& pose) {
    std::lock_guard<std::recursive_mutex> lock(mu_);
    if (finish_requested_) return;
    if (queue_.size() >= capacity_) {
      queue_.pop_front();
      dropped_.Inc();
    }
    queue_.push_back(pose);
    if (!writing_) WriteNext();
  }
  void WriteNext() {
    out_.Clear();
    ToProto(*queue_.front(), &out_);
    queue_.pop_front();
    writing_ = true;
    this->StartWrite(&out_);
  }
  void DoFinish() {
    if (finished_) return;
    finished_ = true;
    this->Finish(pending_status_);
  }

  const size_t capacity_;
  Counter& dropped_;
  mutable std::recursive_mutex mu_;
  std::deque<SharedPoseResult> queue_;
  v1::PoseFrame out_;
  bool writing_ = false, finish_requested_ = false, finished_ = false;
  grpc::Status pending_status_;
  std::shared_ptr<Sink> sink_;
};

}  // namespace fisherposer::server
