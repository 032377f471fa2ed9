# Seeds overlay: every configuration trained once per seed, and
# results/tables/seeds.csv (mean and 95 % interval per configuration, paired differences).
# The first seed's models are the plain results/models/pam/{config} ones (reused, not retrained);
# each other seed s trains results/models/pam/seed{s}/{config}: 5x the training of a profile.
# Use on top of a profile: --configfile configs/seeds.yaml (quick) or configs/tiny.yaml
# configs/seeds.yaml.
pam:
  seeds: [0, 1, 2, 3, 4]
