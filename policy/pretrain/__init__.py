"""Pre-training of the touch models the policies read (issue 6): the tactile autoencoder, the Cross-Modal
Predictor (CMP) with its event encoder and VQ contact primitives, their configs, data, trainer and
checkpoints, `cmp inspect` (metrics, t-SNE), real-recording import, the synthetic CMP corpus, and the
randomization specs of the pre-training and sim-to-real corpora (*.yaml). See docs/policy.md.

Nothing here imports policy.family; the family imports this room (its frozen touch models, the tactile
normalisation, the checkpoint format).
"""
