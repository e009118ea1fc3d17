"""Training pipelines that put the GPS core, the worlds and the networks together."""
