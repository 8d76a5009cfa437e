# Minigrid's FourRooms (MiniGrid-FourRooms-v0, seed 0): turn left, turn right, forward; a goal is the agent's cell.
# Run it: uvfa preset minigrid_fourrooms (a `dvc exp run -S ...` of these keys; docs/worlds.md).
env:
  name: gym
  id: MiniGrid-FourRooms-v0
  seed: 0
  actions: [0, 1, 2]          # left, right, forward (1,040 states: 260 cells x 4 headings)
  goal: agent_cell
  gamma: 0.95
generate:
  steps: 100000
horde:
  updates: 40000000            # about 3 x 10^5 a demon: tabular Q-learning over 30+ steps needs many passes
matrix:
  rows: distinct
factorise:
  rank: 24                    # action gaps are a factor gamma: rank 7 leaves errors above them
regress:
  steps: 40000
  goal_features: coords
bootstrap:
  steps: 50000                # 10^4 updates leave 1,040 states x 260 goals near random (quality 0.03)
  goal_features: coords
