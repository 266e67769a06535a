# Which limbs should compensate? 2,000 random initial states of case 2-1's kind (angles of
# limbs #1, #3, #4 and the limb mass drawn), each run with one of four sets of compensating
# limbs; the others keep their nominal motion. Figures: the reduction against each axis
# and by set (srl-jax sweep configs/sweeps/compensating_subsets.yaml --out out/subsets).
config: ../paper.yaml
mode: random
episodes: 2000
seed: 0
base_case: "2-1"
chunk_size: 500
axes:
  compensating: {values: [["1"], ["1", "3"], ["1", "4"], ["1", "3", "4"]]}
  theta0_deg.1: {low: -60, high: 60}
  theta0_deg.3: {low: -90, high: 30}
  theta0_deg.4: {low: -60, high: 60}
  mass_percent_bm: {low: 5, high: 20}
