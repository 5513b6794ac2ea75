#!/usr/bin/env bash
# Every study of the README, one command each: a sweep into studies/out/NAME, then its
# report table (studies/results/NAME.csv, the runs in NAME_runs.csv) and figure (studies/NAME.png).
# Usage: bash studies/run_all.sh [NAME ...]   (default: all; rerunning skips finished runs)
set -euo pipefail
cd "$(dirname "$0")/.."
swarm() { python3 -m swarm_des.cli "$@"; }
mkdir -p studies/results
study() {  # NAME METRIC X [report flags...]
    local name=$1 metric=$2 x=$3; shift 3
    swarm sweep --study "studies/$name.toml" --out "studies/out/$name" --workers 2
    swarm report "studies/out/$name" --metric "$metric" "$@" --x "$x" \
        --csv "studies/results/$name.csv" --plot "studies/$name.png"
    cp "studies/out/$name/results.csv" "studies/results/${name}_runs.csv"
}
run() {
    case $1 in
        seed_robots) study seed_robots aggregation_time seed_fraction --metric messages_sent ;;
        convergence) study convergence periods decisions --metric first_agreement_periods --metric steps ;;
        loss_consensus) study loss_consensus periods loss --metric messages_sent ;;
        loss_roles) study loss_roles final_time loss --metric message_copies --success bijection ;;
        role_messages) study role_messages message_copies robots --by robots --success bijection ;;
        *) echo "unknown study $1" >&2; exit 2 ;;
    esac
}
for name in "${@:-seed_robots convergence loss_consensus loss_roles role_messages}"; do
    for n in $name; do run "$n"; done
done
