# Compile flags shared by the Cortex-M4F image (via arm-none-eabi.cmake) and the host build of
# the same sources (via CMakeLists.txt), so both run the same float arithmetic:
# - -ffp-contract=off: no fused multiply-add (the M4F has VFMA.F32, x86-64 without -mfma has
#   none); each + and * is one IEEE-754 float operation on both;
# - -fno-exceptions -fno-rtti -DEIGEN_NO_MALLOC: what a drive firmware builds with;
# - the warnings: the headers must compile clean with them (-Wdouble-promotion catches a float
#   build silently computing in soft-float double on the M4F).
set(SERVO_UIO_FW_CXX_FLAGS "-std=c++17 -O2 -ffp-contract=off -fno-exceptions -fno-rtti -DEIGEN_NO_MALLOC")
set(SERVO_UIO_FW_C_FLAGS "-std=c11 -O2 -ffp-contract=off")
set(SERVO_UIO_FW_WARNINGS "-Wall -Wextra -Werror -Wconversion -Wdouble-promotion")
