# 100,000 random initial states (angles and rates of limbs #1, #3, #4) and limb masses of
# the paper system: srl-jax sweep configs/sweeps/random_100k.yaml --out out/random_100k
config: ../paper.yaml
mode: random
episodes: 100000
seed: 0
chunk_size: 2048
axes:
  theta0_deg.1: {low: -60, high: 60}
  theta0_deg.3: {low: -90, high: 30}
  theta0_deg.4: {low: -60, high: 60}
  omega0_deg_s.1: {low: -20, high: 20}
  omega0_deg_s.3: {low: -20, high: 20}
  omega0_deg_s.4: {low: -20, high: 20}
  mass_percent_bm: {low: 5, high: 20}
