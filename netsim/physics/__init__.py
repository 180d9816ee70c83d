"""Physics: deployment and mobility, the channel, the radio (SINR, BLER), the plants. Pure numpy/scipy:
no SimPy, no messages."""
