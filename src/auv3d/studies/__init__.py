"""Studies: what combines training and analysis into a result a user asks for: the
reproduction report (`reproduce`), the demo and the benchmark."""
