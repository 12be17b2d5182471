#!/usr/bin/env bash
# facebooth batch against real Slurm: a one-node cluster on this
# machine from Debian's slurm-wlm and munge — munged, slurmctld and slurmd in
# the foreground with a generated slurm.conf in a temporary folder (own ports,
# own munge socket and key, state and spool there too: nothing under /etc is
# read or written) — then a 3-shot manifest over generated clips submitted
# with `facebooth batch --slurm --submit`: a prepare job for the two target
# clips and a 3-task array job after it. Checks the three outputs, the
# results file (every shot done, current, run by its array task) and that a
# second submit has nothing to do.
# Exit 77 (ctest: skipped) with the reason when the programs are missing or
# the daemons cannot start (no root, no munge key permissions, a container
# that forbids them); any other failure exits 1.
#
#   tests/batch/slurm_test.sh BIN_DIR [CACHE_DIR]
set -uo pipefail
bin=${1:?usage: slurm_test.sh BIN_DIR [CACHE_DIR]}
export FACEBOOTH_CACHE_DIR=${2:-${FACEBOOTH_CACHE_DIR:-}}
skip() { echo "SKIPPED: $*" >&2; exit 77; }
fail() { echo "FAILED: $*" >&2; exit 1; }
say() { echo "slurm_test: $*" >&2; }

for p in munged slurmctld slurmd sbatch squeue sinfo scontrol; do
  command -v "$p" >/dev/null 2>&1 || skip "$p is not installed (scripts/setup installs slurm-wlm and munge)"
done
[ "$(id -u)" = 0 ] || skip "slurmd must run as root to start jobs as their user (this runs as $(id -un))"
[ -x "$bin/facebooth" ] && [ -x "$bin/facebooth-fixture" ] || fail "$bin/facebooth or facebooth-fixture is missing"

tmp=$(mktemp -d /tmp/facebooth-slurm.XXXXXX)
pids=()
cleanup() {
  local p
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  if [ "${keep:-0}" = 1 ]; then say "kept $tmp for a look"; else rm -rf "$tmp"; fi
}
trap cleanup EXIT
logs() { local f; for f in "$tmp"/munge/munged.log "$tmp"/slurmctld.log "$tmp"/slurmd.log; do
  [ -f "$f" ] && { echo "--- $f" >&2; tail -n 15 "$f" >&2; }; done; }

# munge: its own key and socket.
mkdir -p "$tmp/munge" && chmod 700 "$tmp/munge"
head -c 1024 /dev/urandom >"$tmp/munge/munge.key" && chmod 400 "$tmp/munge/munge.key"
sock=$tmp/munge/munge.socket
munged -F --force --key-file="$tmp/munge/munge.key" --socket="$sock" --pid-file="$tmp/munge/munged.pid" \
  --log-file="$tmp/munge/munged.log" --seed-file="$tmp/munge/munged.seed" 2>>"$tmp/munge/munged.log" &
pids+=($!)
for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
[ -S "$sock" ] || { logs; skip "munged did not start (log above)"; }

# Slurm: one node, this machine as slurmd -C sees it, two free ports.
host=$(hostname -s)
port=$((20000 + RANDOM % 20000))
node=$(slurmd -C 2>/dev/null | head -n 1 | sed 's/ UpTime=.*//')
case "$node" in NodeName=*) ;; *) skip "slurmd -C cannot describe this machine" ;; esac
node=$(echo "$node" | sed "s/^NodeName=[^ ]*/NodeName=$host/")
mkdir -p "$tmp/state" "$tmp/spool"
cat >"$tmp/slurm.conf" <<EOF
ClusterName=facebooth-test
SlurmctldHost=$host
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
$node State=UNKNOWN
PartitionName=facebooth Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$tmp/slurm.conf
slurmctld -D -f "$SLURM_CONF" >>"$tmp/slurmctld.log" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >>"$tmp/slurmd.log" 2>&1 &
pids+=($!)
state=
for _ in $(seq 60); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null | head -n 1)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || { logs; skip "the one-node cluster did not come up (node state '${state:-none}'; logs above)"; }
say "slurmctld and slurmd up on $host:$port, node idle"

# Three shots over three short generated clips: two share a target.
work=$tmp/shots
mkdir -p "$work"
for c in "take1 5" "take2 9" "plate1 31" "plate2 17"; do
  set -- $c
  "$bin/facebooth-fixture" motion --out "$work/$1.mp4" --frames 8 --seed "$2" >/dev/null 2>&1 ||
    fail "facebooth-fixture could not make $1.mp4 (is .cache/photos there? run scripts/setup)"
done
cat >"$work/shots.toml" <<EOF
[defaults]
quality_stride = 4
[[shot]]
id = "a"
source = "take1.mp4"
target = "plate1.mp4"
output = "out/a.mp4"
[[shot]]
id = "b"
source = "take2.mp4"
target = "plate1.mp4"
output = "out/b.mp4"
[[shot]]
id = "c"
source = "take1.mp4"
target = "plate2.mp4"
output = "out/c.mp4"
mask = "mouth"
EOF
job=$("$bin/facebooth" batch "$work/shots.toml" --slurm --submit --partition facebooth --jobs 2) ||
  { keep=1; logs; fail "facebooth batch --slurm --submit failed"; }
case "$job" in ''|*[!0-9]*) fail "--submit printed '$job', not a job id" ;; esac
grep -q '^#SBATCH --array=0-2%2$' "$work/shots.batch/slurm/shots.sbatch" || fail "shots.sbatch has no --array=0-2%2"
[ -f "$work/shots.batch/slurm/prepare.sbatch" ] || fail "no prepare.sbatch (two targets to prepare)"
say "submitted: array job $job (after its prepare job)"

SECONDS=0
while [ -n "$(squeue -h 2>/dev/null)" ]; do
  [ $SECONDS -gt 420 ] && { keep=1; squeue >&2; logs; fail "the jobs did not finish in 420 s"; }
  say "waiting ($SECONDS s): $(squeue -h -o '%i:%T' | tr '\n' ' ')"
  sleep 5
done
say "queue empty after $SECONDS s"

status=$("$bin/facebooth" batch "$work/shots.toml" --status)
echo "$status" >&2
echo "$status" | grep -q "^3 shots: 3 done, 0 stale, 0 failed, 0 running, 0 pending" ||
  { keep=1; cat "$work"/shots.batch/logs/* >&2; fail "not every shot is done"; }
for s in a b c; do
  frames=$("$bin/facebooth" probe "$work/out/$s.mp4" | sed -n 's/^frames: *//p')
  [ "$frames" = 8 ] || fail "out/$s.mp4 has '${frames}' frames, not 8"
  grep -q "\"job\": \"$job\"" "$work/shots.batch/results.json" || fail "results.json does not name array job $job"
done
[ "$(ls "$work/shots.batch/prepared" | wc -l)" = 2 ] || fail "expected 2 prepared targets"
again=$("$bin/facebooth" batch "$work/shots.toml" --slurm --submit 2>&1)
echo "$again" | grep -q "nothing to submit" || fail "a second submit should have nothing to do: $again"
say "passed: 3 shots rendered by Slurm array job $job"
