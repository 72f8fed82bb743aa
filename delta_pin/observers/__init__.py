"""Disturbance observers and the adaptive compensation gain."""

from .adaptive_gain import AdaptiveGain
from .super_twisting import ObserverGains, SuperTwistingObserver

__all__ = ["AdaptiveGain", "ObserverGains", "SuperTwistingObserver"]
