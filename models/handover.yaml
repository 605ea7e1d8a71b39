format: tcg-bt/1
tolerance: 0.05
relations: allen
fallback: null
max_wait: 5.0
transitions: [Reach_Out, wave_Off]
nodes:
  Offer_Item: {duration: 3.0691346153846153, timeout: 3.1977857142857142, count: 52, terminal: 0, start: 30,
    waits: true, group: 0}
  Release_Grip: {duration: 0.9881875, timeout: 0.0, count: 16, terminal: 16, start: 0, waits: true, group: 1}
  Retract_Arm: {duration: 1.4938620689655173, timeout: 0.30222727272727257, count: 29, terminal: 7, start: 0,
    waits: true, group: 1}
  Stow_Item: {duration: 1.9909999999999997, timeout: 0.0, count: 7, terminal: 7, start: 0, waits: true,
    group: 1}
edges:
- {origin: Offer_Item, destination: Release_Grip, trigger: Reach_Out, wait: 0.6103750000000001, count: 16}
- {origin: Offer_Item, destination: Retract_Arm, trigger: Reach_Out, wait: 0.7514666666666663, count: 15}
- {origin: Offer_Item, destination: Retract_Arm, trigger: TIMEOUT, wait: 3.1977857142857142, count: 14}
- {origin: Offer_Item, destination: Stow_Item, trigger: wave_Off, wait: 0.6285714285714289, count: 7}
- {origin: Retract_Arm, destination: Offer_Item, trigger: TIMEOUT, wait: 0.30222727272727257, count: 22}
groups:
- members: [Offer_Item]
  features: [T, R]
  ambiguous: 0
  factors:
    T: {Reach_Out: '0', TIMEOUT: '0', wave_Off: '1'}
    R: {b: '0', bi: '1', d: '0', none: '0', oi: '0'}
  tables:
  - features: [T, R]
    counts:
      0|0: {Retract_Arm: 29}
      0|1: {Release_Grip: 16}
      1|0: {Stow_Item: 1}
      1|1: {Stow_Item: 6}
  - features: [T]
    counts:
      '0': {Release_Grip: 16, Retract_Arm: 29}
      '1': {Stow_Item: 7}
  - features: []
    counts:
      (): {Release_Grip: 16, Retract_Arm: 29, Stow_Item: 7}
- members: [Release_Grip, Retract_Arm, Stow_Item]
  features: [L, K]
  ambiguous: 0
  factors:
    L: {Release_Grip: '0', Retract_Arm: '1', Stow_Item: '0'}
    K: {'1': '0', '2': '0', '3': '1'}
  tables:
  - features: [L, K]
    counts:
      0|0: {END: 22}
      0|1: {END: 1}
      1|0: {Offer_Item: 22}
      1|1: {END: 7}
  - features: [L]
    counts:
      '0': {END: 23}
      '1': {END: 7, Offer_Item: 22}
  - features: []
    counts:
      (): {END: 30, Offer_Item: 22}
summary:
  demonstrations: 30
  longest: 6
  sources: [tcg_bt/data/handover/train]
