"""NeME's own ergoCub description: a generated URDF (``ergoCub.urdf``) and its generator."""
