# `svip tables` (svip.evaluation.tables): the paper's Tables I and II on held-out seeds, every
# agent on every setup with the same seeds, referee and episode limit (docs/evaluation.md).
out: runs/tables                 # <out>/<agent>/<setup>.jsonl (one trial a line), tables.md/.json/.png
seed: 100000                     # first seed: never used while developing (docs/evaluation.md)
agents: [svip, dp, act]
tables:
  I: {setups: [id, xy-ood, xyh-ood], trials: 50}
  II: {setups: [unreachable, unsafe], trials: 20}
quick: {trials: 1, agents: [svip], setups: [id]}   # --quick: a smoke run
# The paper's success % (Table I: ACT, DP, SViP; Table II: SViP) and Table II's sequence length
# and planning time, shown beside this project's.
paper:
  success:
    id: {ACT: 44, DP: 54, SViP: 100}
    xy-ood: {ACT: 38, DP: 42, SViP: 100}
    xyh-ood: {ACT: 2, DP: 12, SViP: 88}
    unreachable: {SViP: 55}
    unsafe: {SViP: 70}
  sequence_length: {id: 7.0, unreachable: 11.0, unsafe: 11.6}
  planning_time_s: {id: 7.55, unreachable: 12.36, unsafe: 27.39}
