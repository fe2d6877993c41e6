#!/usr/bin/env bash
# make docker-check: start the engine if needed, build the image (on a locally built Debian
# base when no registry is reachable), run the image's default command (make run) on the
# quick pipeline (RUN_ARGS=--quick) with a host folder mounted on /app/out, check that every
# figure, table and manifest came out and that the rerun step said why it skipped (quick
# runs have no committed twin), then that without a mount the container says where its
# output goes, then that `docker stop` and Ctrl-C mid-run checkpoint the running runs and
# the same `docker run` resumes them.
set -euo pipefail
cd "$(dirname "$0")/.."
IMAGE=${IMAGE:-mpt-nce-repro:check}
BASE=${BASE:-}
LOCAL_BASE=mpt-nce-base:bookworm-tini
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
        say "building the local base $BASE with debootstrap (Debian bookworm + python3, make, tini)"
        root=$(mktemp -d)
        debootstrap --variant=minbase --include=python3,python3-venv,make,tini,ca-certificates \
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

# stop = checkpoint: `docker stop` mid-run (SIGTERM through tini to the whole job) ends
# each running run with resume.pt at the episode it reached, inside the grace period, exit
# 143; the same `docker run` resumes them. Then Ctrl-C without -t (docker kill -s INT):
# exit 130, checkpoints again.
STOP_OUT=${CHECK_OUT%/run}-stop
STOP_ARGS="--quick --seeds 0 --set episodes=400"  # 4 runs, 2 at a time, no checkpoint
GRACE=30                                          # of their own before their end at 400
rm -rf "$STOP_OUT" && mkdir -p "$STOP_OUT"
shost=$(cd "$STOP_OUT" && pwd)
stop_run() {  # $1: how to stop it (stop | INT); prints the exit code and seconds taken
    local name=mpt-nce-check-stop-$$-$1 code t_a t_b
    docker run -d --name "$name" -e RUN_ARGS="$STOP_ARGS" -e JOBS=2 \
        -v "$shost:/app/out" "$IMAGE" >/dev/null
    for _ in $(seq 300); do  # both running runs past their first progress line
        [ "$(docker logs "$name" 2>&1 | grep -c ': episode ')" -ge 2 ] && break
        sleep 0.5
    done
    docker logs "$name" >"$STOP_OUT.$1.log" 2>&1
    t_a=$(date +%s.%N)
    if [ "$1" = stop ]; then docker stop -t "$GRACE" "$name" >/dev/null
    else docker kill -s INT "$name" >/dev/null; docker wait "$name" >/dev/null; fi
    t_b=$(date +%s.%N)
    code=$(docker inspect -f '{{.State.ExitCode}}' "$name")
    docker logs "$name" >"$STOP_OUT.$1.log" 2>&1
    docker rm "$name" >/dev/null
    echo "$code $(awk -v a="$t_a" -v b="$t_b" 'BEGIN {printf "%.1f", b - a}')"
}
checkpoints() {  # each resume.pt and the episode it holds (read with the image's torch)
    docker run --rm -v "$shost:/app/out" --entrypoint python "$IMAGE" -c '
import pathlib
from reproduce.run.checkpoint import load_checkpoint
out = pathlib.Path("/app/out")
for f in sorted(out.glob("run/runs/*/*/seed*/resume.pt")):
    episode = load_checkpoint(f)["episode"]
    print(f"  {f.relative_to(out)}: episode {episode}")'
}
read -r code secs < <(stop_run stop)
say "docker stop -t $GRACE mid-run: exit $code after $secs s (log: $STOP_OUT.stop.log)"
[ "$code" -eq 143 ] || { tail -20 "$STOP_OUT.stop.log"; say "expected exit 143"; exit 1; }
awk -v s="$secs" -v g="$GRACE" 'BEGIN {exit !(s < g)}' || { say "not inside the grace period"; exit 1; }
n=$(find "$STOP_OUT/run/runs" -name resume.pt | wc -l)
[ "$n" -eq 2 ] || { say "expected 2 resume.pt (the running runs), found $n"; exit 1; }
checkpoints
read -r code secs < <(stop_run INT)
say "Ctrl-C without -t (docker kill -s INT) mid-run: exit $code after $secs s"
[ "$code" -eq 130 ] || { tail -20 "$STOP_OUT.INT.log"; say "expected exit 130"; exit 1; }
checkpoints
t3=$(date +%s)
docker run --rm -e RUN_ARGS="$STOP_ARGS" -e JOBS=2 -v "$shost:/app/out" "$IMAGE" \
    >"$STOP_OUT.resume.log" 2>&1 || { tail -20 "$STOP_OUT.resume.log"; say "resume failed"; exit 1; }
say "the same docker run again: finished in $(($(date +%s) - t3)) s (log: $STOP_OUT.resume.log)"
n=$(find "$STOP_OUT/run/runs" -name manifest.json | wc -l)
[ "$n" -eq 4 ] || { say "expected 4 run manifests after the resume, found $n"; exit 1; }
resumed=$(grep -l '"resumes": [1-9]' "$STOP_OUT"/run/runs/*/*/seed*/manifest.json | wc -l)
[ "$resumed" -ge 2 ] || { say "expected the stopped runs to be resumed, $resumed were"; exit 1; }
grep -h '"resumes"' "$STOP_OUT"/run/runs/*/*/seed*/manifest.json | sort | uniq -c | \
    sed 's/^/  manifests with/'
[ -z "$(find "$STOP_OUT/run/runs" -name resume.pt)" ] || { say "resume.pt left behind"; exit 1; }
say "ok: stopped runs checkpointed where they were and resumed ($resumed of 4 manifests)"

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
