# Minigrid's DoorKey 8x8 (MiniGrid-DoorKey-8x8-v0, seed 0): the carried key and the door are part of the state; a
# goal is the agent's cell. Drop (action 4) is left out: it lets the key lie on any cell (9,210 states with it).
# Run it: uvfa preset minigrid_doorkey_8x8 (a `dvc exp run -S ...` of these keys; docs/worlds.md).
env:
  name: gym
  id: MiniGrid-DoorKey-8x8-v0
  seed: 0
  actions: [0, 1, 2, 3, 5]    # left, right, forward, pick up, toggle (open the door)
  goal: agent_cell
  gamma: 0.95
generate:
  steps: 200000
horde:
  updates: 10000000            # about 6 x 10^5 a demon
matrix:
  rows: distinct
factorise:
  rank: 12                    # of 16 training goals (31 cells, half of them demons)
regress:
  steps: 40000
  goal_features: coords
bootstrap:
  goal_features: coords
