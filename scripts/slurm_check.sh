#!/usr/bin/env bash
# The README's Slurm claim checked on a real Slurm: a one-node cluster on localhost (Debian's
# slurm-wlm and munge), the README's 3-task scan array, one running task preempted with
# SIGTERM and requeued, scan-merge after the array, and the merged table compared byte for
# byte with an unsharded run of the same scan. The batch script and the commands are read
# out of README.md (between the `slurm-check` markers), so the README is what runs here.
#
# Usage: scripts/slurm_check.sh [VESTIM_BINARY]   (run as root; .ci/run runs it)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VESTIM=$(realpath "${1:-${VESTIM:-target/debug/vestim}}")
[ -x "$VESTIM" ] || { echo "slurm-check: no vestim binary at $VESTIM (cargo build first)"; exit 1; }
started=$(date +%s)
say() { echo "slurm-check [$(( $(date +%s) - started )) s]: $*"; }

need=()
for pkg in slurm-wlm munge; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if [ "${#need[@]}" -gt 0 ]; then
    say "installing ${need[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi

W=$(mktemp -d /tmp/vestim-slurm.XXXXXX)
chmod 755 "$W"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
}
trap cleanup EXIT

# --- munge: a fresh key, the daemon on its own socket --------------------------------------
mkdir -p "$W/munge"
chown munge: "$W/munge" 2>/dev/null || true
dd if=/dev/urandom bs=1 count=1024 of="$W/munge/munge.key" status=none
chown munge: "$W/munge/munge.key" 2>/dev/null || true
chmod 400 "$W/munge/munge.key"
MUNGE_SOCKET="$W/munge/munge.socket"
runuser -u munge -- /usr/sbin/munged --key-file="$W/munge/munge.key" --socket="$MUNGE_SOCKET" \
    --pid-file="$W/munge/munged.pid" --log-file="$W/munge/munged.log" --seed-file="$W/munge/seed"
pids+=("$(cat "$W/munge/munged.pid")")

# --- slurm.conf: one node, this machine ------------------------------------------------------
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mkdir -p "$W/state" "$W/spool" "$W/log"
cat > "$W/slurm.conf" <<CONF
ClusterName=vestimci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$MUNGE_SOCKET
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobRequeue=1
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldLogFile=$W/log/slurmctld.log
SlurmdLogFile=$W/log/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$W/slurm.conf"
/usr/sbin/slurmctld -D -i >"$W/log/slurmctld.out" 2>&1 &
pids+=($!)
/usr/sbin/slurmd -D >"$W/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 60); do
    sinfo -h -o %T 2>/dev/null | grep -qE '^idle' && break
    sleep 1
done
sinfo -h -o %T | grep -qE '^idle' || {
    say "the node did not come up"; tail -20 "$W"/log/*; exit 1; }
say "one-node cluster up on $host ($cpus CPUs)"

# --- the README's commands, in a shared folder ------------------------------------------------
readme_block() {  # the code block after the marker <!-- slurm-check:$1 -->
    awk -v m="<!-- slurm-check:$1 -->" '$0==m {f=1; next} f && /^```/ {if (n++) exit; next} f && n==1' "$ROOT/README.md"
}
J="$W/job"
mkdir -p "$J/bin"
ln -s "$VESTIM" "$J/bin/vestim"
export PATH="$J/bin:$PATH"
cd "$J"
readme_block sbatch > scan.sbatch
readme_block data > data.sh
[ -s scan.sbatch ] && [ -s data.sh ] || { say "README.md lacks the slurm-check blocks"; exit 1; }
say "running the README's data step"
bash -euo pipefail data.sh

job=$(sbatch --parsable scan.sbatch)
say "submitted array job $job"
# Preempt task 2 once it is running and has saved at least one finished network.
shard="scan/scan.shard-2-of-3.csv"
for _ in $(seq 600); do
    state=$(squeue -h -j "${job}_2" -o %T 2>/dev/null || true)
    rows=$( [ -f "$shard" ] && tail -n +2 "$shard" | wc -l || echo 0)
    [ "$state" = RUNNING ] && [ "$rows" -ge 1 ] && break
    sleep 0.2
done
[ "$state" = RUNNING ] || {
    say "task 2 was not caught running with a network saved (state '${state:-gone}', $rows rows):"
    say "it must outlast the README's --checkpoint; raise the scan's size there"
    cat scan-2.log 2>/dev/null || true; squeue || true; tail -5 "$W"/log/slurmd.log || true; exit 1; }
before=$rows
say "task 2 running with $before networks saved: scancel --signal=TERM ${job}_2"
scancel --signal=TERM "${job}_2"
for _ in $(seq 300); do
    state=$(squeue -h -j "${job}_2" -o %T 2>/dev/null || true)
    case "$state" in RUNNING|COMPLETING) sleep 0.2 ;; *) break ;; esac
done
grep -q "interrupt" scan-2.log || { say "task 2 did not see the SIGTERM"; cat scan-2.log; exit 1; }
saved=$(tail -n +2 "$shard" | wc -l)
say "task 2 stopped with $saved networks saved; scontrol requeue ${job}_2"
scontrol requeue "${job}_2"
# Slurm holds a requeued job for about two minutes before it may start again; release it now.
scontrol update JobId="${job}_2" StartTime=now
for _ in $(seq 1500); do
    [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break
    sleep 0.2
done
[ -z "$(squeue -h -j "$job")" ] || { say "the array did not finish"; squeue; exit 1; }
grep -q "resuming .*: $saved networks already trained" scan-2.log || {
    say "the requeued task 2 did not resume its $saved saved networks"; cat scan-2.log; exit 1; }
say "array done; task 2 resumed its $saved networks"

readme_block merge > merge.sh
bash -euo pipefail merge.sh

# --- the same scan unsharded, and the byte comparison -----------------------------------------
unsharded=$(awk '/^srun /{f=1} f' scan.sbatch | sed -e 's/^srun //' -e 's/\\$//' | tr '\n' ' ' \
    | sed -e 's# --shard [^ ]*##' -e 's# --out [^ ]*# --out whole#')
say "unsharded run: $unsharded"
bash -c "$unsharded" > whole.log 2>&1 || { cat whole.log; exit 1; }
if cmp scan/scan.csv whole/scan.csv; then
    say "merged scan.csv equals the unsharded run's byte for byte ($(($(wc -l < whole/scan.csv) - 1)) networks)"
else
    say "merged and unsharded tables differ"; diff scan/scan.csv whole/scan.csv | head; exit 1
fi
say "done in $(( $(date +%s) - started )) s"
