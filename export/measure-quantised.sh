#!/usr/bin/env bash
# Success of f32 / w8 / w8a8 blobs against the f32 checkpoints, same evaluation seeds, and
# chosen-action agreement on held-out states (README, "Export and inspect").
#   bash export/measure-quantised.sh DIR
# DIR holds the datasets and checkpoints of the README's commands: reach.mvd, regions4.mvd,
# wvf-{dqn,bcq}-{reach,regions4}/ and dvf-{reach,regions4}/. Results go to DIR/results.txt.
set -euo pipefail
dir=${1:?usage: measure-quantised.sh DIR}
mv=${MICROVALUE:-microvalue}
episodes=${EPISODES:-500}
seed=1000003
wvf_tasks=${WVF_TASKS:-"A A|B !A (A|B)&!C"}
dvf_tasks=${DVF_TASKS:-"A|B"}
# DVF on regions4 runs 27 x N x K denoiser passes per step for 50-step episodes: fewer episodes.
dvf_regions_episodes=${DVF_REGIONS_EPISODES:-200}
cd "$dir"
out=results.txt
: > "$out"
rate() { grep -o '"success_rate":[0-9.e-]*' | cut -d: -f2; }
for s in reach regions4; do
  for m in wvf-dqn wvf-bcq dvf; do
    ck=$m-$s
    [ -d "$ck" ] || continue
    if [ "$s" = reach ]; then tasks=reach; elif [ "$m" = dvf ]; then tasks=$dvf_tasks; else tasks=$wvf_tasks; fi
    for mode in f32 w8 w8a8; do
      "$mv" export --checkpoint "$ck" --mode $mode --calibration $s.mvd --out $ck-$mode.mvb --json > $ck-$mode.report.json
    done
    n=$episodes; [ "$m-$s" = dvf-regions4 ] && n=$dvf_regions_episodes
    for task in $tasks; do
      targs=(--scenario $s); [ "$task" = reach ] || targs+=(--task "$task")
      if [ $m = dvf ]; then
        if [ $s = reach ]; then
          base=$("$mv" dvf eval --checkpoint $ck --data $s.mvd --episodes $n --seed $seed | grep -o '= [0-9.]*%' | tr -d '=% ')
        else
          base=$("$mv" dvf eval --checkpoint $ck --data $s.mvd --episodes $n --seed $seed --tasks "$task" | grep -o '= [0-9.]*%' | tr -d '=% ')
        fi
      else
        base=$(echo "scale=1; 100 * $("$mv" eval --checkpoint $ck "${targs[@]}" --episodes $n --seed $seed --json | rate) / 1" | bc)
      fi
      line="$s $m $task episodes=$n checkpoint=$base%"
      for mode in f32 w8 w8a8; do
        r=$("$mv" eval --model $ck-$mode.mvb "${targs[@]}" --episodes $n --seed $seed --json | rate)
        line="$line $mode=$(echo "scale=1; 100 * $r / 1" | bc)%"
      done
      echo "$line" | tee -a "$out"
    done
    for mode in w8 w8a8; do
      echo "$s $m $mode agreement $(grep -o '"agreed":[0-9]*,"decisions"\|"decisions":[0-9]*,"agreed":[0-9]*' $ck-$mode.report.json) bytes $(grep -o '"blob_bytes":[0-9]*' $ck-$mode.report.json)" | tee -a "$out"
    done
  done
done
