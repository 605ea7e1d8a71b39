demonstrations:
  - name: a
    actions:
      - [COMMAND, 2001-02-30, 2.0]
