"""tgrasp_train: datasets, models, training and evaluation over tgrasp shards.

The package is laid out now so the workspace matches the design card; its
datasets and models arrive with the training issue, once the generator writes
shards to learn from.
"""
