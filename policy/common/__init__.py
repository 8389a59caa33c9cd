"""Parts both rooms use and neither owns: the ResNet-18 trunk (the CMP's vision predictor, the policies'
cameras and the vla-tresnet touch pathway) and the random image shift (both trainers)."""
