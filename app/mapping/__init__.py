"""The Feature Points Set mapping: normalization, Generalized Distance, optimizers and the Mapper."""
