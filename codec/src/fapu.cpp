#include "facecast/codec/fapu.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace facecast::codec {
namespace {

double unit_from(double distance, const char* what) {
    if (!std::isfinite(distance) || distance <= 0)
        throw std::invalid_argument(std::string("neutral face distance ") + what +
                                    " must be positive, got " + std::to_string(distance));
    return distance / Fapu::kDistanceDivisor;
}

}  // namespace

Fapu Fapu::from_neutral_face(const NeutralFaceDistances& d) {
    Fapu f;
    f.es = unit_from(d.eye_separation, "ES0");
    f.ens = unit_from(d.eye_nose_separation, "ENS0");
    f.mns = unit_from(d.mouth_nose_separation, "MNS0");
    f.mw = unit_from(d.mouth_width, "MW0");
    f.irisd = unit_from(d.iris_diameter, "IRISD0");
    return f;
}

double Fapu::size_of(FapUnit unit) const {
    switch (unit) {
        case FapUnit::None:
            return 0;
        case FapUnit::IRISD:
            return irisd;
        case FapUnit::ES:
            return es;
        case FapUnit::ENS:
            return ens;
        case FapUnit::MNS:
            return mns;
        case FapUnit::MW:
            return mw;
        case FapUnit::AU:
            return kAngleUnitRadians;
    }
    return 0;
}

}  // namespace facecast::codec
