"""Parts both rooms use and neither owns: the ResNet-18 trunk (the CMP's vision predictor, the policies'
cameras and the vla-tresnet touch pathway), the random image shift, and the trainers' shared machinery:
the checkpoint file (`checkpoint`) and the checkpointed Workspace with its seeding and metrics log
(`training`)."""
