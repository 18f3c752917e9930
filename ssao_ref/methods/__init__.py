"""The screen-space methods: HBAO (one or several sampled layers), the bilateral filters, dual resolution."""
