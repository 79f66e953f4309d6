/* perez.c - the Perez et al. (1993) all-weather sky: clearness, brightness
 * and the coefficients of the paper's Table 1 (DESIGN.md 6.1). */
#include <math.h>

#include "perez.h"
#include "quadrature.h"

/* Perez, Seals & Michalsky (1993), Solar Energy 50(3), Table 1: per clearness
 * bin, a1..a4, b1..b4, c1..c4, d1..d4, e1..e4. */
static const double perez_table[8][20] = {
    {1.3525, -0.2576, -0.2690, -1.4366, -0.7670, 0.0007, 1.2734, -0.1233, 2.8000, 0.6004, 1.2375, 1.0000, 1.8734,
     0.6297, 0.9738, 0.2809, 0.0356, -0.1246, -0.5718, 0.9938},
    {-1.2219, -0.7730, 1.4148, 1.1016, -0.2054, 0.0367, -3.9128, 0.9156, 6.9750, 0.1774, 6.4477, -0.1239, -1.5798,
     -0.5081, -1.7812, 0.1080, 0.2624, 0.0672, -0.2190, -0.4285},
    {-1.1000, -0.2515, 0.8952, 0.0156, 0.2782, -0.1812, -4.5000, 1.1766, 24.7219, -13.0812, -37.7000, 34.8438,
     -5.0000, 1.5218, 3.9229, -2.6204, -0.0156, 0.1597, 0.4199, -0.5562},
    {-0.5484, -0.6654, -0.2672, 0.7117, 0.7234, -0.6219, -5.6812, 2.6297, 33.3389, -18.3000, -62.2500, 52.0781,
     -3.5000, 0.0016, 1.1477, 0.1062, 0.4659, -0.3296, -0.0876, -0.0329},
    {-0.6000, -0.3566, -2.5000, 2.3250, 0.2937, 0.0496, -5.6812, 1.8415, 21.0000, -4.7656, -21.5906, 7.2492, -3.5000,
     -0.1554, 1.4062, 0.3988, 0.0032, 0.0766, -0.0656, -0.1294},
    {-1.0156, -0.3670, 1.0078, 1.4051, 0.2875, -0.5328, -3.8500, 3.3750, 14.0000, -0.9999, -7.1406, 7.5469, -3.4000,
     -0.1078, -1.0750, 1.5702, -0.0672, 0.4016, 0.3017, -0.4844},
    {-1.0000, 0.0211, 0.5025, -0.5119, -0.3000, 0.1922, 0.7023, -1.6317, 19.0000, -5.0000, 1.2438, -1.9094, -4.0000,
     0.0250, 0.3844, 0.2656, 1.0468, -0.3788, -2.4517, 1.4656},
    {-1.0500, 0.0289, 0.4260, 0.3590, -0.3250, 0.1156, 0.7781, 0.0025, 31.0625, -14.5000, -46.1148, 55.3750, -7.2312,
     0.4050, 13.3500, 0.6234, 1.5000, -0.6426, 1.8564, 0.5636},
};

/* Upper clearness limits of bins 1..7; bin 8 is open above. */
static const double epsilon_edges[7] = {1.065, 1.230, 1.500, 1.950, 2.800, 4.500, 6.200};

void pv_perez_parameters(double zs, double dhi, double dni, int day_of_year, pvacc_perez_parameters *out)
{
    const double kappa = 1.041, z3 = kappa * zs * zs * zs;
    out->epsilon = ((dhi + dni) / dhi + z3) / (1 + z3);
    /* Kasten & Young (1989), zenith angle in degrees. */
    double zs_deg = zs * 180 / M_PI;
    out->air_mass = 1 / (cos(zs) + 0.50572 * pow(96.07995 - zs_deg, -1.6364));
    /* Spencer (1971): the day's eccentricity correction. */
    double g = 2 * M_PI * (day_of_year - 1) / 365.0;
    double eccentricity = 1.000110 + 0.034221 * cos(g) + 0.001280 * sin(g) + 0.000719 * cos(2 * g) +
                          0.000077 * sin(2 * g);
    out->extraterrestrial_normal = 1367 * eccentricity;
    out->delta = dhi * out->air_mass / out->extraterrestrial_normal;
    int bin = 0;
    while (bin < 7 && out->epsilon >= epsilon_edges[bin]) bin++;
    out->bin = bin + 1;
    const double *t = perez_table[bin], dl = out->delta;
    out->a = t[0] + t[1] * zs + dl * (t[2] + t[3] * zs);
    out->b = t[4] + t[5] * zs + dl * (t[6] + t[7] * zs);
    out->e = t[16] + t[17] * zs + dl * (t[18] + t[19] * zs);
    if (bin == 0) {
        out->c = exp(pow(dl * (t[8] + t[9] * zs), t[10])) - t[11];
        out->d = -exp(dl * (t[12] + t[13] * zs)) + t[14] + dl * t[15];
    } else {
        out->c = t[8] + t[9] * zs + dl * (t[10] + t[11] * zs);
        out->d = t[12] + t[13] * zs + dl * (t[14] + t[15] * zs);
    }
}

pvacc_status pvacc_perez_get_parameters(double sun_altitude_deg, double dhi, double dni, int day_of_year,
                                        pvacc_perez_parameters *out)
{
    if (!out || !(sun_altitude_deg > 0 && sun_altitude_deg <= 90) || !(dhi > 0 && dhi <= PVACC_MAX_IRRADIANCE) ||
        !(dni >= 0 && dni <= PVACC_MAX_IRRADIANCE) || day_of_year < 1 || day_of_year > 366)
        return PVACC_ERROR_INVALID_ARGUMENT;
    pv_perez_parameters((90 - sun_altitude_deg) * M_PI / 180, dhi, dni, day_of_year, out);
    return PVACC_OK;
}

/* Panel edges on [a, b], geometrically graded towards a (towards_a) or b. */
static int graded_edges(double a, double b, int towards_a, int panels, double *edges)
{
    for (int k = 0; k <= panels; ++k) {
        double f = k == 0 ? 0 : pow(0.3, panels - k); /* 0, r^(n-1), ..., r, 1 */
        edges[towards_a ? k : panels - k] = towards_a ? a + (b - a) * f : b - (b - a) * f;
    }
    return panels;
}

/* A product rule in (cos Z, azimuth): cos Z split at the sun and where the
 * gradation 1 + a exp(b / cos Z) crosses 0 (lv is clamped beyond) or is
 * held (PV_PEREZ_GRADATION_MIN_COS), panels
 * graded towards the sun in both coordinates, so that the circumsolar cusp of
 * exp(d gamma) sits on geometrically refined panel corners (hp refinement:
 * the error falls exponentially with the panel count). */
double pv_perez_horizontal(const pvacc_perez_parameters *p, const double sun[3])
{
    enum { ORDER = 8, PANELS = 6 };
    double x[ORDER], w[ORDER];
    pv_gauss_legendre(ORDER, 0, 1, x, w);
    const double mu_sun = fmin(fmax(sun[2], 0.0), 1.0);
    double azimuth = atan2(sun[0], sun[1]);
    double cuts[5] = {0, 1, mu_sun, 0, 0};
    int cut_count = 3;
    if (p->a > 0 && p->b > 0) cuts[cut_count++] = PV_PEREZ_GRADATION_MIN_COS; /* the gradation held below */
    double ratio = -1 / p->a;
    if (p->a < 0 && ratio != 1) {
        double mu_star = p->b / log(ratio);
        if (mu_star > 0 && mu_star < 1) cuts[cut_count++] = mu_star;
    }
    for (int i = 1; i < cut_count; ++i)
        for (int j = i; j > 0 && cuts[j] < cuts[j - 1]; --j) {
            double t = cuts[j];
            cuts[j] = cuts[j - 1], cuts[j - 1] = t;
        }
    double mu_edges[3 * 2 * PANELS + 1], phi_edges[2 * PANELS + 1], e[PANELS + 1];
    int mu_count = 0;
    for (int k = 0; k + 1 < cut_count; ++k) {
        double a = cuts[k], b = cuts[k + 1], mid = 0.5 * (a + b);
        if (!(b - a > 1e-15)) continue;
        /* graded towards the sun's end; uniform halves elsewhere would do, but
         * grading both ends costs nothing and also resolves the horizon */
        graded_edges(a, mid, 1, PANELS, e);
        for (int q = 0; q < PANELS; ++q) mu_edges[mu_count++] = e[q];
        graded_edges(mid, b, 0, PANELS, e);
        for (int q = 0; q < PANELS; ++q) mu_edges[mu_count++] = e[q];
    }
    mu_edges[mu_count] = 1;
    graded_edges(azimuth, azimuth + M_PI, 1, PANELS, e);
    for (int q = 0; q < PANELS; ++q) phi_edges[q] = e[q];
    graded_edges(azimuth + M_PI, azimuth + 2 * M_PI, 0, PANELS, e);
    for (int q = 0; q <= PANELS; ++q) phi_edges[PANELS + q] = e[q];
    double cos_phi[2 * PANELS * ORDER], sin_phi[2 * PANELS * ORDER], w_phi[2 * PANELS * ORDER];
    for (int j = 0; j < 2 * PANELS; ++j)
        for (int c = 0; c < ORDER; ++c) {
            double phi = phi_edges[j] + (phi_edges[j + 1] - phi_edges[j]) * x[c];
            cos_phi[j * ORDER + c] = cos(phi), sin_phi[j * ORDER + c] = sin(phi);
            w_phi[j * ORDER + c] = w[c] * (phi_edges[j + 1] - phi_edges[j]);
        }
    double sum = 0;
    for (int i = 0; i < mu_count; ++i)
        for (int a = 0; a < ORDER; ++a) {
            double mu = mu_edges[i] + (mu_edges[i + 1] - mu_edges[i]) * x[a];
            double wm = w[a] * (mu_edges[i + 1] - mu_edges[i]), s = sqrt(fmax(0.0, 1 - mu * mu));
            if (!(mu > 0)) continue;
            double gradation = pv_perez_gradation(p, mu);
            if (!(gradation > 0) || !isfinite(gradation)) continue;
            double row = 0;
            for (int k = 0; k < 2 * PANELS * ORDER; ++k) {
                double cos_gamma = s * (sin_phi[k] * sun[0] + cos_phi[k] * sun[1]) + mu * sun[2];
                cos_gamma = fmin(1.0, fmax(-1.0, cos_gamma));
                double gamma = acos(cos_gamma);
                double indicatrix = pv_perez_indicatrix(p, gamma, cos_gamma);
                if (indicatrix > 0) row += w_phi[k] * indicatrix; /* clamped at 0 */
            }
            sum += wm * mu * gradation * row;
        }
    return sum;
}
