demonstrations:
  - name: a
    actions:
      - [COMMAND, !!int zero, 2.0]
