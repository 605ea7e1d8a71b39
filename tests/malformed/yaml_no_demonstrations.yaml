transitions: [CORRECT]
