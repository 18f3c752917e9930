"""The study: what accuracy costs in time, and its figures."""
