# Where does compensation help? A grid over the initial angles of limbs #1 and #4 (deg),
# starting at rest, limb #3 at 0, on the paper system (srl-jax sweep, figures: heat maps).
config: ../paper.yaml
mode: grid
chunk_size: 256
axes:
  theta0_deg.1: {values: [-60, -40, -20, 0, 20, 40, 60]}
  theta0_deg.4: {values: [-60, -40, -20, 0, 20, 40, 60]}
  mass_percent_bm: {values: [5, 10, 15, 20]}
