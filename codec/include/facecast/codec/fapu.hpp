// Facial animation parameter units (FAPU), section 2 of ../shared/reference/mpeg4-fba.md.
//
// A FAPU is a distance on the neutral face divided by 1024 (ES0, ENS0, MNS0, MW0, IRISD0), or
// the angle unit AU = 1e-5 rad. A FAP value v in unit U moves its feature point by v * U.
#pragma once

#include "facecast/codec/fap.hpp"

namespace facecast::codec {

// The five distances measured on a neutral face, in model units (metres, say).
struct NeutralFaceDistances {
    double eye_separation = 0;         // ES0: between the pupils (3.5 to 3.6)
    double eye_nose_separation = 0;    // ENS0: pupil line down to the nose (9.15)
    double mouth_nose_separation = 0;  // MNS0: nose bottom (9.15) to mouth middle (2.2)
    double mouth_width = 0;            // MW0: between the lip corners (8.3 to 8.4)
    double iris_diameter = 0;          // IRISD0: upper to lower eyelid (3.1 to 3.3)
};

struct Fapu {
    static constexpr double kAngleUnitRadians = 1e-5;
    static constexpr double kDistanceDivisor = 1024.0;

    double es = 0;     // ES0 / 1024
    double ens = 0;    // ENS0 / 1024
    double mns = 0;    // MNS0 / 1024
    double mw = 0;     // MW0 / 1024
    double irisd = 0;  // IRISD0 / 1024

    // Throws std::invalid_argument if a distance is not positive and finite.
    static Fapu from_neutral_face(const NeutralFaceDistances& d);

    // The size of one unit: a model distance for the five distance units, radians for AU,
    // 0 for FapUnit::None.
    double size_of(FapUnit unit) const;

    // The displacement (model units) or rotation (radians) of a FAP's value.
    double to_model(int fap_number, double value) const {
        return value * size_of(fap_info(fap_number).unit);
    }
};

}  // namespace facecast::codec
