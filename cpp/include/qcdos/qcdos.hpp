// Umbrella header: the whole firmware (Eigen and the C++ standard library only).
#pragma once

#include "qcdos/status.hpp"
#include "qcdos/dimensions.hpp"
#include "qcdos/fixed_vector.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos/zoom_parameter.hpp"
#include "qcdos/observer.hpp"
#include "qcdos/state_coder.hpp"
#include "qcdos/crc16.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/agent_model.hpp"
#include "qcdos/agent.hpp"
#include "qcdos/linear_plant.hpp"
