"""What tests of several packages share: real emulator processes, bench commands run as a user runs them."""
