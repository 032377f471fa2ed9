# Tiny profile: the whole DAG in well under 3 minutes, for the test suite (overlay on config.yaml).
results: results-tiny   # its own folder: a tiny run never touches the quick results/
babble:
  steps: 2000
simulate:
  resolution: 16
  steps: 60
  episodes: {train: 2, val: 1, test: 2}   # two test episodes: the bootstrap intervals have a spread
ddm:
  epochs: 10
  batch_size: 64   # 25 steps an epoch on tiny's 1600 triplets: a usable model in ~1 s
  lr: 0.003
  grid: {hidden: [64], depth: [2], dropout: [0.1]}
label:
  mc_passes: 10
pam:
  grid:
    cells: [ConvLSTM, ConvGRU]
    conditioning: [SA]
    modalities: [D]
  extra: []          # config.yaml's SA-DF pair: not needed to exercise the DAG
  channels: [4, 8]
  epochs: 1
  batch_size: 16
hri:
  subjects: 3
  folds: {train: 1, val: 1, test: 1}
  steps: 100
  resolution: 16
  grid: {cells: [ConvLSTM], conditioning: [SA], modalities: [D, F]}
  timing: {idle_s: [0.2, 0.6], walk_m: [0.8, 1.2], hold_s: [0.1, 0.2], wait_s: [0.2, 0.6]}
  heldout_steps: 60
  pam: {epochs: 1}
  curve: {configs: [SA-only], subjects: [1, 2], steps: 100,   # the rules, not the study: the
          long: {subjects: 1, steps: [60, 100]}, samples: 100, max_epochs: 2}   # fastest model
scenarios:
  bar1_cw:
    episodes: {test: 2}   # config.yaml's 20 for the quick headline: tiny keeps simulate's 2
avoid:   # episodes short and few (the tests check behaviour, not rates); reactive, random,
  # vision and sa run in tests/test_avoid.py's own episodes (each controller here is two jobs)
  controllers: [none, ssm, plan, oracle]
  ssm_distances: [0.1, 0.3]
  data: {train: 2, val: 1, test: 1}
  branches: {episodes: 1, rate: 0.2}
  dagger: {rounds: 1, episodes: 1, rate: 0.2}   # one DAgger-style round, kept or not
  steps: 40
  test_scenarios: [bar1_cw]   # the two-bar scenarios run the same code
  episodes: {val: 1, test: 2}
  pam: {plan: {plan_steps: 3}}
  taus: [0.5, 1.0]
  random_rates: [0.05, 0.2]
  bootstrap: {samples: 50, level: 0.95}
