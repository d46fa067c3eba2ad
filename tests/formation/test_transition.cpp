#include <doctest/doctest.h>

#include "formation/transition.hpp"
