#!/usr/bin/env bash
# Run a command on a machine of a fraction of this one's speed: a cgroup v1 cpu group whose CFS quota is
# SPEED x the CPUs (0.5 CPU of 2 at 0.25) and whose SCHED_FIFO/RR budget is SPEED of each CPU (the loop's
# realtime nodes can take their FIFO priority inside it; a group without that budget refuses them, EPERM).
# The command's children inherit the group. Root only; the group is removed when the command ends.
#   tests/slow_machine.sh [--speed 0.25] [--measure] [COMMAND ARGS...]
# --measure first prints, for a CFS busy loop (alone, and beside a second one) and a SCHED_FIFO one, the rate
# inside the group over the rate of a CFS loop outside it (just before and after), and the share of a CPU
# it got. The CFS quota is the group's: a CFS task alone in it gets twice SPEED of a CPU on 2 CPUs.
set -euo pipefail

speed=0.25
measure=0
while [ $# -gt 0 ]; do
    case "$1" in
        --speed) speed="$2"; shift 2 ;;
        --measure) measure=1; shift ;;
        --) shift; break ;;
        -*) echo "slow_machine.sh: unknown option $1 (--speed FRACTION, --measure)" >&2; exit 2 ;;
        *) break ;;
    esac
done
[ "$measure" = 1 ] || [ $# -gt 0 ] || { echo "slow_machine.sh: nothing to run (a command, or --measure)" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "slow_machine.sh: needs root (it creates a cgroup)" >&2; exit 1; }
root=/sys/fs/cgroup/cpu
[ -w "$root/cpu.rt_runtime_us" ] || { echo "slow_machine.sh: needs cgroup v1's cpu controller with real-time groups at $root" >&2; exit 1; }
awk -v s="$speed" 'BEGIN { exit !(s > 0 && s < 1) }' || { echo "slow_machine.sh: --speed must be in (0, 1), got $speed" >&2; exit 2; }

# 10-ms periods: with HZ=250 the kernel charges a group by the 4-ms tick, so shorter periods only make
# the charge lumpier; 10 ms keeps a 1-kHz loop's stalls to a few samples.
period_us=10000
cpus=$(nproc)
cfs_quota_us=$(awk -v s="$speed" -v n="$cpus" -v p="$period_us" 'BEGIN { printf "%d", s * n * p }')
rt_runtime_us=$(awk -v s="$speed" -v p="$period_us" 'BEGIN { printf "%d", s * p }')
[ "$cfs_quota_us" -ge 1000 ] || { echo "slow_machine.sh: --speed $speed is below the kernel's 1-ms CFS quota" >&2; exit 2; }

group="$root/slow_machine.$$"
mkdir "$group"
leave() {
    echo $$ > "$root/tasks"
    for _ in $(seq 50); do rmdir "$group" 2>/dev/null && return; sleep 0.1; done
    echo "slow_machine.sh: $group still holds tasks ($(tr '\n' ' ' < "$group/tasks")); remove it when they end" >&2
}
trap leave EXIT
echo "$period_us" > "$group/cpu.cfs_period_us"
echo "$cfs_quota_us" > "$group/cpu.cfs_quota_us"
echo "$period_us" > "$group/cpu.rt_period_us"
echo "$rt_runtime_us" > "$group/cpu.rt_runtime_us"
echo "slow_machine.sh: $group: CFS $cfs_quota_us us per $period_us us (of $cpus CPUs), FIFO/RR $rt_runtime_us us per $period_us us of each CPU" >&2

spin() {  # a busy loop of SECONDS: prints its iterations per second and the share of a CPU it got
    python3 -c '
import sys, time
end = time.monotonic() + float(sys.argv[1]); n = 0; w0 = time.monotonic(); c0 = time.process_time()
while time.monotonic() < end:
    for _ in range(2000):
        n += 1
print(n / (time.monotonic() - w0), (time.process_time() - c0) / (time.monotonic() - w0))' "$1"
}
inside() { (echo "$BASHPID" > "$group/tasks"; "$@"); }
factor() {  # KIND COMMAND...: COMMAND's spin inside over the mean of a CFS spin outside before and after it
    read -r before _ < <(spin 2)
    read -r rate share < <(inside "${@:2}")
    read -r after _ < <(spin 2)
    awk -v k="$1" -v r="$rate" -v b="$before" -v a="$after" -v s="$share" \
        'BEGIN { printf "slow_machine.sh: %s busy loop: %.3f of the rate outside (%.1f M/s against %.1f, %.1f), %.3f of a CPU\n", k, 2 * r / (a + b), r / 1e6, b / 1e6, a / 1e6, s }' >&2
}
if [ "$measure" = 1 ]; then
    factor CFS spin 4
    factor "one of two CFS" bash -c "$(declare -f spin); spin 4 >/dev/null & spin 4; wait"
    factor SCHED_FIFO chrt -f 10 bash -c "$(declare -f spin); spin 4"
fi
[ $# -gt 0 ] || exit 0
echo $$ > "$group/tasks"
status=0
"$@" || status=$?
exit "$status"
