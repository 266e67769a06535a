# The same 100,000 random episodes as random_100k.yaml, in GPU-sized chunks (8192 episodes
# vmapped at once): srl-jax sweep configs/sweeps/random_100k_gpu.yaml --out out/random_100k
config: ../paper.yaml
mode: random
episodes: 100000
seed: 0
chunk_size: 8192
batch: 8192
axes:
  theta0_deg.1: {low: -60, high: 60}
  theta0_deg.3: {low: -90, high: 30}
  theta0_deg.4: {low: -60, high: 60}
  omega0_deg_s.1: {low: -20, high: 20}
  omega0_deg_s.3: {low: -20, high: 20}
  omega0_deg_s.4: {low: -20, high: 20}
  mass_percent_bm: {low: 5, high: 20}
