#!/bin/bash
# Pearson r of our eGeMAPS spectral LLDs vs openSMILE, and Praat F0 agreement, for every WAV.
# usage (repo root): nodes/features/examples/compare_all.sh   [GGFLOW_DATA=/work/shared/data]
set -e
D=${GGFLOW_DATA:-/work/shared/data}; R=$D/../reference/expected; T=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p ggflow-features --example features_csv
O=$(mktemp -d)
printf "%-16s" file; for c in Loud alpha hamm s0-500 s500-1500 flux mfcc1 mfcc2 mfcc3 mfcc4 f0-agree; do printf "%10s" $c; done; echo
for w in $(find $D/speech $D/paired -name '*.wav' | sort); do b=$(basename $w .wav)
  [ -f $R/$b.egemaps.csv ] || continue
  $T/release/examples/features_csv $w $O/$b.csv --set spectral 2>/dev/null || continue
  $T/release/examples/features_csv $w $O/$b.f0.csv --set f0 2>/dev/null
  printf "%-16s" $(echo $b | sed "s/sense_and_sensibility_01_austen_64kb-/libri-/; s/_x_1_0//")
  python3 $D/../reference/compare.py $O/$b.csv $R/$b.egemaps.csv | grep -E '_sma3 ' | grep -v missing \
    | sed 's/.*r= *\([-0-9.na]*\).*/\1/' | tr '\n' ' ' | xargs printf "%10s"
  python3 $D/../reference/compare.py $O/$b.f0.csv $R/$b.praat_f0.csv --time-col time --nz | grep f0_hz | sed 's/.*voicing-agree=//' | xargs printf "%10s"; echo
done
rm -rf $O
