"""Programs, not library: tools that drive the library from outside (benchmarks, stress runs,
the topic tool). Nothing in the library imports them."""
