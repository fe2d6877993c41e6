#!/usr/bin/env bash
# make docker-check: start the engine if needed, build the image (on a locally built Debian
# base when no registry is reachable), run the image's default command (make run) on the
# quick pipeline (RUN_ARGS=--quick) with a host folder mounted on /app/out, check that every
# figure, table and manifest came out and that the rerun step said why it skipped (quick
# runs have no committed twin), then that without a mount the container says where its
# output goes.
set -euo pipefail
cd "$(dirname "$0")/.."
IMAGE=${IMAGE:-mpt-nce-repro:check}
BASE=${BASE:-}
LOCAL_BASE=mpt-nce-base:bookworm
CHECK_OUT=${DOCKER_CHECK_OUT:-out/docker-check}

say() { echo "docker-check: $*"; }

if ! docker info >/dev/null 2>&1; then
    command -v dockerd >/dev/null || { say "no Docker engine (install docker.io)"; exit 1; }
    say "starting dockerd"
    (dockerd >/tmp/dockerd.log 2>&1 &)
    for _ in $(seq 60); do docker info >/dev/null 2>&1 && break; sleep 1; done
    docker info >/dev/null 2>&1 || { say "dockerd did not come up (see /tmp/dockerd.log)"; exit 1; }
fi

if [ -z "$BASE" ]; then
    BASE=$LOCAL_BASE
    if ! docker image inspect "$BASE" >/dev/null 2>&1; then
        say "building the local base $BASE with debootstrap (Debian bookworm + python3, make)"
        root=$(mktemp -d)
        debootstrap --variant=minbase --include=python3,python3-venv,make,ca-certificates \
            bookworm "$root" http://deb.debian.org/debian >/tmp/debootstrap.log 2>&1
        # containers reach the registries through this machine's CA bundle only
        cp /etc/ssl/certs/ca-certificates.crt "$root/etc/ssl/certs/ca-certificates.crt"
        tar -C "$root" -c . | docker import \
            --change 'ENV PIP_CERT=/etc/ssl/certs/ca-certificates.crt' \
            --change 'ENV LANG=C.UTF-8' - "$BASE" >/dev/null
        rm -rf "$root"
    fi
fi

commit=$(git rev-parse HEAD 2>/dev/null || echo unknown)
dirty=false
if [ -n "$(git status --porcelain --untracked-files=no -- . ':(exclude)results' 2>/dev/null)" ]; then
    dirty=true
fi
t0=$(date +%s)
docker build -q --build-arg BASE="$BASE" --build-arg COMMIT="$commit" \
    --build-arg DIRTY="$dirty" -t "$IMAGE" . >/dev/null
t1=$(date +%s)
say "built $IMAGE on $BASE in $((t1 - t0)) s ($(docker image inspect -f '{{.Size}}' "$IMAGE" | awk '{printf "%.2f GB", $1 / 1e9}'))"

rm -rf "$CHECK_OUT" && mkdir -p "$CHECK_OUT"
host=$(cd "$CHECK_OUT" && pwd)
docker run --rm -e RUN_ARGS=--quick -e JOBS=2 -v "$host:/app/out" "$IMAGE" \
    >"$CHECK_OUT.log" 2>&1 || { tail -20 "$CHECK_OUT.log"; say "run failed"; exit 1; }
t2=$(date +%s)
say "the default command (make run, RUN_ARGS=--quick) in the container: $((t2 - t1)) s (log: $CHECK_OUT.log)"
grep -q "rerun comparison skipped: none of its 8 finished run(s) has a committed twin" \
    "$CHECK_OUT.log" || { tail -20 "$CHECK_OUT.log"; say "no rerun-step line"; exit 1; }
grep -q "## Summary" "$CHECK_OUT.log" || { say "no summary on the last screen"; exit 1; }
if grep -q "no host folder is mounted" "$CHECK_OUT.log"; then
    say "the container says /app/out is not mounted, but it is"; exit 1
fi
CHECK_OUT=$CHECK_OUT/run

# without a mount: the notice comes first, before any training (the run is then stopped)
name=mpt-nce-check-nomount-$$
docker run -d --name "$name" -e RUN_ARGS=--quick "$IMAGE" >/dev/null
notice=1
for _ in $(seq 60); do
    if docker logs "$name" 2>&1 | grep -q "no host folder is mounted on /app/out"; then
        notice=0; break
    fi
    sleep 1
done
docker rm -f "$name" >/dev/null
[ "$notice" -eq 0 ] || { say "without a mount the container did not say so"; exit 1; }
say "without a mount the container says where its output goes and how to mount"

missing=0
for f in README.md tables/table4.csv tables/table4.md tables/table5.csv tables/table5.md \
         tables/prediction_rate.csv tables/prediction_rate.md tables/seed_metrics.csv \
         tables/runs.csv tables/README.md \
         figures/fig5_prediction_curves.png figures/fig6_prediction_bars.png \
         figures/fig9_tracking_curves.png figures/fig10_tracking_bars.png \
         figures/fig4_prediction_scenes.png figures/fig7_tracking_no_mutation.png \
         figures/fig8_tracking_mutation.png; do
    [ -s "$CHECK_OUT/$f" ] || { say "missing $f"; missing=1; }
done
n=$(find "$CHECK_OUT/runs" -name manifest.json | wc -l)
[ "$n" -eq 8 ] || { say "expected 8 run manifests, found $n"; missing=1; }
if ! grep -q "\"commit\": \"$commit\"" "$(find "$CHECK_OUT/runs" -name manifest.json | head -1)"; then
    say "manifests do not record commit $commit"; missing=1
fi
[ "$missing" -eq 0 ] || exit 1
say "ok: every figure and table, 8 manifests with commit $commit"
