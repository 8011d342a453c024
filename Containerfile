# The `orchard` image for Kubernetes (deploy/k8s/) or any container runtime:
#
#   podman build -t registry.example.com/orchard:0.1.0 -f Containerfile .
#   docker build -t registry.example.com/orchard:0.1.0 -f Containerfile .
#
# Debian 12 (bookworm) in both stages, with the system packages of
# scripts/install-deps.sh --build-only (OpenCV 4.6 and FFmpeg 5.1 as in the
# development setup). The build stage is the official Rust image on bookworm
# (Debian's own rustc is too old for edition 2024). Not built on the project's
# machines (they cannot pull base images); the packages and the build command
# are the ones the tests use.

FROM docker.io/library/rust:1.95-bookworm AS build
WORKDIR /src
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN ./scripts/install-deps.sh --build-only && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cargo build --release --locked --bin orchard \
 && install -m 0755 target/release/orchard /usr/local/bin/orchard

FROM docker.io/library/debian:12
# The -dev packages bring exactly the shared libraries the binary links to
# (a larger image than naming the runtime libraries one by one, but it cannot
# drift from the build stage).
COPY scripts/install-deps.sh /usr/local/share/orchard/install-deps.sh
RUN /usr/local/share/orchard/install-deps.sh --build-only && rm -rf /var/lib/apt/lists/*
COPY --from=build /usr/local/bin/orchard /usr/local/bin/orchard
RUN orchard --version
WORKDIR /data
ENTRYPOINT []
CMD ["orchard", "--help"]
