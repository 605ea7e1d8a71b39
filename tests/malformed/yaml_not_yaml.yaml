demonstrations: [
