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

# hadolint ignore=DL3008
RUN if ! command -v make >/dev/null; then \
        apt-get update && apt-get install -y --no-install-recommends make \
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
CMD ["make", "run", "MOUNT=/app/out"]
