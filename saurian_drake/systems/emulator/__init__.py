"""The robot emulated on CAN: drives and the boom node that answer the hardware branch."""
