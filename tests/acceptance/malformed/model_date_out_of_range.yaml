format: tcg-bt/1
tolerance: 0.05
relations: allen
fallback: ABORT
max_wait: 2001-02-30
transitions: [CORRECT, INCORRECT]
nodes:
  ABORT: {duration: 0.5, timeout: 0.0, count: 33, terminal: 33, start: 0, waits: true, group: 0}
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
  factors:
    L: {ABORT: '0', PROMPT: '0', REWARD: '1'}
    T: {CORRECT: '0', INCORRECT: '1', TIMEOUT: '1'}
    K: {'1': '0', '2': '0', '3': '0', '4': '1', '5': '2'}
  tables:
  - features: [L, T, K]
    counts:
      0|0|0: {REWARD: 51}
      0|0|1: {REWARD: 18}
      0|1|0: {PROMPT: 193}
      0|1|1: {ABORT: 33}
      0|1|2: {END: 33}
      1|1|0: {END: 60}
      1|1|1: {END: 12}
      1|1|2: {END: 18}
  - features: [L, T]
    counts:
      0|0: {REWARD: 69}
      0|1: {ABORT: 33, END: 33, PROMPT: 193}
      1|1: {END: 90}
  - features: [L]
    counts:
      '0': {ABORT: 33, END: 33, PROMPT: 193, REWARD: 69}
      '1': {END: 90}
  - features: []
    counts:
      (): {ABORT: 33, END: 123, PROMPT: 193, REWARD: 69}
- members: [COMMAND]
  features: [T]
  ambiguous: 0
  factors:
    T: {CORRECT: '0', INCORRECT: '1', TIMEOUT: '1'}
  tables:
  - features: [T]
    counts:
      '0': {REWARD: 21}
      '1': {PROMPT: 102}
  - features: []
    counts:
      (): {PROMPT: 102, REWARD: 21}
summary:
  demonstrations: 123
  longest: 6
  sources: [tcg_bt/data/object_naming/train]
