grpc:
  listen: 127.0.0.1:0
auth:
  tokens: [a, "b@lobby|stage"]
sessions:
  max: 8
  idle_timeout_s: 2.5
