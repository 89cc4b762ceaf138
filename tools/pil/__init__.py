"""Processor-in-the-loop: the C twin built for an ARM Cortex-M4 and run under QEMU (docs/pil.md)."""
