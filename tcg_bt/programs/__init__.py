"""Programs, not library: tools that drive the library from outside (benchmarks, soak, stress
runs, the topic tool, `tcg-bt run`, the experiments of section VI and the learning curve). They may use the simulated humans (`sim_humans`);
nothing in the library imports them."""
