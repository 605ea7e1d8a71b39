demonstrations:
  - name: a
    actions:
      - ['COMMAND|PROMPT', 0.0, 2.0]
