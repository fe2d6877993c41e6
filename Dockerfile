# A thin layer over the README's own commands: `make setup` installs, `make run` is the main
# job (reproduce-all: the protocol retrained into /app/out/run, then its figures, tables and
# verdicts there, then its rerun comparison against the committed /app/results).
# Mount a host folder on /app/out to keep what the run writes (and to resume it):
#   docker run --rm -v "$PWD/out:/app/out" IMAGE        # -> out/run/ on the host
# Without a mount, `make run` says where the output went, at its start and at its end.
#
# BASE: any Debian-like image with python3.11, python3-venv and make. Where no registry is
# reachable, `make docker-check` builds one locally with debootstrap (tests/docker_check.sh).
# COMMIT / DIRTY: the checkout the image was built from, recorded in every run's manifest
# (the image holds no .git).
ARG BASE=python:3.11-slim
FROM ${BASE}

# tini: the container's init (see ENTRYPOINT); make, the default command's
# hadolint ignore=DL3008
RUN if ! command -v make >/dev/null || ! command -v tini >/dev/null; then \
        apt-get update && apt-get install -y --no-install-recommends make tini \
        && rm -rf /var/lib/apt/lists/*; fi

WORKDIR /app
COPY . /app
RUN make setup PYTHON_BIN=python3

ARG COMMIT=unknown
ARG DIRTY=unknown
# the paper's numbers are package data (/app/reproduce/paper_data), out of reach of a mount
ENV PATH="/app/.venv/bin:${PATH}" \
    REPRODUCE_COMMIT=${COMMIT} \
    REPRODUCE_DIRTY=${DIRTY}

# no VOLUME: the committed /app/results stay visible (the comparison's reference), and an
# unmounted /app/out is detected and reported instead of vanishing into an anonymous volume
# PID 1 is tini, not make: as PID 1 make acted on neither SIGINT nor SIGTERM, so neither
# `docker stop` nor Ctrl-C stopped the training (`docker stop` ended in SIGKILL, no
# checkpoint). -g passes each signal to make's whole process group: the driver and its
# workers checkpoint every running run and stop (reproduce/run/stopping.py), make exits
# by the same signal and the container with 143 (docker stop) or 130 (Ctrl-C, with or
# without -t); the same `docker run` resumes
ENTRYPOINT ["tini", "-g", "--"]
CMD ["make", "run", "MOUNT=/app/out"]
