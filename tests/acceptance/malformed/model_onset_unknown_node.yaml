format: tcg-bt/1
tolerance: 0.05
relations: allen
fallback: ABORT
max_wait: 5.0
transitions: [CORRECT, INCORRECT]
nodes:
  ABORT: {duration: 2.002969696969697, timeout: 0.0, count: 33, terminal: 33, start: 0, waits: true, group: 0}
  COMMAND: {duration: 2.546869918699187, timeout: 3.196551020408163, count: 123, terminal: 0, start: 123,
    waits: true, group: 1}
  PROMPT: {duration: 2.9839186440677965, timeout: 3.1987438016528924, count: 295, terminal: 0, start: 0,
    waits: true, group: 0}
  REWARD: {duration: 1.4928444444444446, timeout: 0.0, count: 90, terminal: 90, start: 0, waits: true,
    group: 0}
edges:
- {origin: COMMAND, destination: PROMPT, trigger: INCORRECT, wait: 0.7597358490566037, count: 53}
- {origin: COMMAND, destination: PROMPT, trigger: TIMEOUT, wait: 3.196551020408163, count: 49}
- {origin: COMMAND, destination: REWARD, trigger: CORRECT, wait: 0.7264285714285714, count: 21}
- {origin: PROMPT, destination: ABORT, trigger: INCORRECT, wait: 0.6430714285714288, count: 14}
- {origin: PROMPT, destination: ABORT, trigger: TIMEOUT, wait: 3.197736842105263, count: 19}
- {origin: PROMPT, destination: PROMPT, trigger: INCORRECT, wait: 0.7805714285714286, count: 91}
- {origin: PROMPT, destination: PROMPT, trigger: TIMEOUT, wait: 3.1989313725490196, count: 102}
- {origin: PROMPT, destination: REWARD, trigger: CORRECT, wait: 0.7702898550724637, count: 69}
groups:
- members: [ABORT, PROMPT, REWARD]
  features: [L, T, K]
  ambiguous: 0
  selection: {criterion: leave-one-out, score: 1.0, runner_up: L+T+R+K, runner_up_score: 1.0, candidates: 3}
  factors:
    L: {ABORT: '0', PROMPT: '1', REWARD: '0'}
    T: {CORRECT: '0', INCORRECT: '1', TIMEOUT: '2'}
    K: {'1': '0', '2': '0', '3': '0', '4': '1', '5': '1'}
  tables:
  - features: [L, T, K]
    counts:
      0|2|0: {END: 60}
      0|2|1: {END: 63}
      1|0|0: {REWARD: 51}
      1|0|1: {REWARD: 18}
      1|1|0: {PROMPT: 91}
      1|1|1: {ABORT: 14}
      1|2|0: {PROMPT: 102}
      1|2|1: {ABORT: 19}
  - features: [L, T]
    factors:
      L: {ABORT: '0', PROMPT: '1', REWARD: '0'}
      T: {CORRECT: '0', INCORRECT: '1', TIMEOUT: '2'}
    counts:
      0|2: {END: 123}
      1|0: {REWARD: 69}
      1|1: {ABORT: 14, PROMPT: 91}
      1|2: {ABORT: 19, PROMPT: 102}
  - features: [L]
    factors:
      L: {ABORT: '0', PROMPT: '1', REWARD: '0'}
    counts:
      '0': {END: 123}
      '1': {ABORT: 33, PROMPT: 193, REWARD: 69}
  - features: []
    factors: {}
    counts:
      (): {ABORT: 33, END: 123, PROMPT: 193, REWARD: 69}
- members: [COMMAND]
  features: [T]
  ambiguous: 0
  selection: {criterion: leave-one-out, score: 1.0, runner_up: L+T, runner_up_score: 1.0, candidates: 5}
  factors:
    T: {CORRECT: '0', INCORRECT: '1', TIMEOUT: '2'}
  tables:
  - features: [T]
    counts:
      '0': {REWARD: 21}
      '1': {PROMPT: 53}
      '2': {PROMPT: 49}
  - features: []
    factors: {}
    counts:
      (): {PROMPT: 102, REWARD: 21}
summary:
  demonstrations: 123
  longest: 6
  sources: [tcg_bt/data/object_naming/train]
perception:
  max_dropout: 0.5
  labels:
    CORRECT:
      count: 90
      durations: [0.502, 0.565736, 0.68454, 0.911123, 1.002235, 1.102459, 1.193]
      margin: 0.180717
      gap: 0.997
      onsets:
      - [DANCE, 0.374, 4.165, 21]
      - [PROMPT, 0.453, 4.901, 69]
    INCORRECT:
      count: 158
      durations: [0.502, 0.565736, 0.68454, 0.828294, 1.102459, 1.102459, 1.197]
      margin: 0.176398
      gap: 0.997
      onsets:
      - [COMMAND, 0.315, 4.203, 53]
      - [PROMPT, 0.367, 4.614, 105]
  turns:
  - [COMMAND, 74, 0]
  - [PROMPT, 174, 0]
