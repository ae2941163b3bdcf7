"""Training: PPO with online mask learning, warm start, checkpoints (installs as `pallet_suite.train`)."""
import pallet_suite.torch_cpu  # noqa: F401  (subnormals flushed: see the module)
