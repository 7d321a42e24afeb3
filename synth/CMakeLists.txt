# (synth) module; targets are added as the module grows.
