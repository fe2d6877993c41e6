# A thin layer over the README's own commands: `make setup` installs, `make run` is the main
# job (reproduce-all: the protocol, then figures, tables and verdicts into /app/results).
# Mount a host folder on /app/results to keep what the run writes (and to resume it).
FROM python:3.11-slim

# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends make \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY . /app
RUN make setup

VOLUME ["/app/results"]
CMD ["make", "run"]
