# The paper's two cases across 1,000 wearers: 1,000 distinct men of the ANSUR II survey
# (drawn with the seed; each episode's body mass, stature, reach, mounts and T10 height are
# his), each with the zero and the non-zero initial state of configs/paper.yaml, limbs at
# 10 %BM of his own body mass. Reports the distribution across wearers, the share helped
# and the worst-off 5 % (population.json, population_max_moment.png):
#   srl-jax sweep configs/sweeps/population_1000.yaml --out out/population
config: ../paper.yaml
mode: grid
seed: 0
chunk_size: 500
axes:
  subject: {population: ansur2_male, count: 1000}
  case: {values: ["1-1", "2-1"]}
