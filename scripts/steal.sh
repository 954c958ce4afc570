# Sourced by the benchmarks: the CPU time the hypervisor stole from this VM (/proc/stat's
# steal, summed over CPUs), in seconds.
stolen_s() { awk -v hz="$(getconf CLK_TCK)" '/^cpu / {printf "%.2f", $9 / hz}' /proc/stat; }
# Seconds stolen since an earlier `stolen_s` reading ($1).
stolen_since() { awk -v a="$1" -v b="$(stolen_s)" 'BEGIN {printf "%.2f", b - a}'; }
