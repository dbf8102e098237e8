# FisherPoser Live: build stage (the project's own scripts on Debian 12), then a slim runtime
# with only the shared libraries the program links, the shipped model, the replay fixtures and
# the web viewer's files (http://HOST:9464/viewer/).
#   docker build -f deploy/docker/Dockerfile -t fisherposer .
FROM debian:12 AS build
RUN apt-get update -q && apt-get install -y -q --no-install-recommends sudo ca-certificates && rm -rf /var/lib/apt/lists/*
# The build records its source path for the shipped model; the runtime keeps the same path.
WORKDIR /src
COPY deploy/scripts/install-deps deploy/scripts/install-deps
RUN bash deploy/scripts/install-deps
COPY . .
RUN rm -rf build && BUILD_TYPE=Release bash deploy/scripts/build

FROM debian:12-slim AS runtime
RUN apt-get update -q && apt-get install -y -q --no-install-recommends \
      libtorch1.13 libopenblas0-pthread libgrpc++1.51 libprotobuf32 libyaml-cpp0.7 libspdlog1.10 \
      libfmt9 libzip4 libboost-program-options1.74.0 libssl3 liblo7 libhidapi-hidraw0 libopenxr-loader1 curl \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/bin/fisherposer /usr/local/bin/fisherposer
COPY --from=build /src/model/weights/fisherposer-default.fpck /src/model/weights/fisherposer-default.fpck
COPY --from=build /src/tests/data /src/tests/data
# The web viewer's page and vendored three.js, where the build told `serve` to look.
COPY --from=build /src/build/share/viewer /src/build/share/viewer
RUN useradd --system --no-create-home fisherposer
USER fisherposer
EXPOSE 50051/tcp 50052/udp 9464/tcp
HEALTHCHECK --interval=5s --timeout=2s --start-period=30s CMD curl -fs http://127.0.0.1:9464/healthz || exit 1
ENTRYPOINT ["/usr/local/bin/fisherposer"]
CMD ["serve"]
