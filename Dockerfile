# A thin layer over the README's own commands: `make setup` installs, `make run` is the main
# job (reproduce-all: the protocol, then figures, tables and verdicts into /app/results).
# Mount a host folder on /app/results to keep what the run writes (and to resume it).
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
RUN make setup PYTHON_BIN=python3 \
    && cp -r /app/results/paper /opt/paper-numbers

ARG COMMIT=unknown
ARG DIRTY=unknown
# the paper's numbers live outside /app/results, where a mounted folder cannot hide them
ENV PATH="/app/.venv/bin:${PATH}" \
    REPRODUCE_PAPER_DIR=/opt/paper-numbers \
    REPRODUCE_COMMIT=${COMMIT} \
    REPRODUCE_DIRTY=${DIRTY}

VOLUME ["/app/results"]
CMD ["make", "run"]
