#pragma once
// What a contact law returns for one pair, and the per-pair state a law may keep.

namespace dem {

// A law without history keeps nothing per pair.
struct NoPairState {};

// A bond transition found while evaluating a pair (only cohesive laws produce them).
enum class BondTransition : unsigned char { none, formed, ruptured };

struct PairForce {
  double normal_force_n = 0.0;  // along n_ij on particle i, repulsive > 0
  BondTransition transition = BondTransition::none;
};

}  // namespace dem
