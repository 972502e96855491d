# swarm-node in an image built FROM scratch: nothing is pulled, so it builds on a machine with no registry.
#
# The build context is staged by docker/build-image.sh from the normal release binary (no second Rust
# build): rootfs/ holds /usr/local/bin/swarm-node (debug info stripped), the few shared libraries `ldd`
# lists (glibc, libm, libgcc_s, the dynamic loader) at their own paths, and an /etc/passwd and /etc/group
# with one unprivileged user. The default heatmap and policy are embedded in the binary.
#
#   docker/build-image.sh [TAG]      # default tag swarm-node:local
FROM scratch
COPY rootfs/ /
# The uid the reports folder must be writable by (docker/run.sh prepares it).
USER 10001:10001
# ~3 threads per drone instead of ~8 (see the zenoh notes); logs go to stderr.
ENV ZENOH_RUNTIME="(rx:(handover:app),tx:(handover:app),acc:(handover:app),net:(handover:app),app:(worker_threads:1,max_blocking_threads:2))" \
    RUST_LOG="info,zenoh=warn"
EXPOSE 7447
ENTRYPOINT ["/usr/local/bin/swarm-node"]
# Configured through SWARM_* environment variables (`swarm-node run --help` lists them).
CMD ["run"]
