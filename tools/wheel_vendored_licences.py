"""Puts the licences of the libraries that `auditwheel repair` vendored into a wheel
into that wheel, as their licences ask (Apache-2.0, section 4: a copy of the licence
and the copyright notices go with every copy of the binaries).

    python tools/wheel_vendored_licences.py WHEEL

auditwheel's software bill of materials (dist-info/sboms/auditwheel.cdx.json) names the
Debian package each vendored library came from. For each package this adds Debian's
copyright file and the full text of every licence that file refers to in
/usr/share/common-licenses to dist-info/licenses/vendored/, writes a summary
(vendored/README.txt: which file, which package and version, which licence), adds the
packages' main licences to the wheel's License-Expression and lists the new files as
License-File. Fails when a vendored library has no Debian package behind it: its licence
would be unknown.
"""
import base64
import hashlib
import json
import re
import sys
import urllib.parse
import zipfile
from pathlib import Path

DEBIAN_DOC = Path("/usr/share/doc")
COMMON_LICENSES = Path("/usr/share/common-licenses")


def main_licence(copyright_text):
    """The License of the `Files: *` paragraph of a machine-readable Debian copyright file."""
    for paragraph in re.split(r"\n\s*\n", copyright_text):
        if re.search(r"(?m)^Files:\s*\*\s*$", paragraph):
            found = re.search(r"(?m)^License:\s*(\S+)", paragraph)
            if found:
                return found.group(1)
    raise SystemExit("wheel_vendored_licences: no 'Files: *' licence in a Debian copyright file")


def debian_packages(sbom):
    """(name, version) of the Debian packages in auditwheel's SBOM; the wheel itself is a pypi component."""
    packages, unknown = [], []
    for component in sbom["components"]:
        purl = component.get("purl", "")
        if purl.startswith("pkg:pypi/"):
            continue
        if not purl.startswith("pkg:deb/"):
            unknown.append(purl or component.get("name"))
            continue
        packages.append((component["name"], urllib.parse.unquote(component["version"])))
    if unknown:
        raise SystemExit(f"wheel_vendored_licences: vendored libraries with no Debian package, licence unknown: {unknown}")
    return packages


def record_line(name, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def add_licences(wheel_path):
    with zipfile.ZipFile(wheel_path) as wheel:
        names = wheel.namelist()
        dist_info = next(n.split("/")[0] for n in names if n.split("/")[0].endswith(".dist-info"))
        sbom = json.loads(wheel.read(f"{dist_info}/sboms/auditwheel.cdx.json"))
        entries = [(info, wheel.read(info)) for info in wheel.infolist()]
    libraries = sorted(n for n in names if ".libs/" in n and not n.endswith("/"))
    packages = debian_packages(sbom)
    if len(packages) != len(libraries):
        raise SystemExit(f"wheel_vendored_licences: {len(libraries)} vendored libraries {libraries} "
                         f"but {len(packages)} Debian packages {packages} in auditwheel's SBOM")

    prefix = f"{dist_info}/licenses/vendored"
    added, licences = {}, []
    summary = ["Libraries vendored into this wheel (adaptive_ppm_native.libs/) by auditwheel, with their",
               "licences. The full texts are beside this file: <package>/copyright is the package's",
               "copyright file as Debian ships it, common-licenses/ the licence texts it refers to.", "",
               "Vendored files:", *[f"  {name}" for name in libraries], "", "From the Debian packages:"]
    for package, version in packages:
        copyright_text = (DEBIAN_DOC / package / "copyright").read_text()
        licence = main_licence(copyright_text)
        licences.append(licence)
        summary.append(f"  {package} {version}: {licence} (see {package}/copyright)")
        added[f"{prefix}/{package}/copyright"] = copyright_text.encode()
        referred = re.findall(r"/usr/share/common-licenses/([A-Za-z0-9+-]+(?:\.[0-9]+)*)", copyright_text)
        for text_name in sorted({*referred, licence}):
            if (COMMON_LICENSES / text_name).is_file():
                added[f"{prefix}/common-licenses/{text_name}"] = (COMMON_LICENSES / text_name).read_bytes()
        if f"{prefix}/common-licenses/{licence}" not in added:
            raise SystemExit(f"wheel_vendored_licences: no full text of {licence} ({package}) in {COMMON_LICENSES}")
    added[f"{prefix}/README.txt"] = ("\n".join(summary) + "\n").encode()

    metadata_name, record_name = f"{dist_info}/METADATA", f"{dist_info}/RECORD"
    licence_files = [name[len(f"{dist_info}/licenses/"):] for name in added]
    records = []
    temporary = wheel_path.with_suffix(".tmp")
    with zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as out:
        for info, data in entries:
            if info.filename == record_name:
                continue
            if info.filename == metadata_name:
                data = extend_metadata(data.decode(), licences, licence_files).encode()
            out.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
            if not info.filename.endswith("/"):
                records.append(record_line(info.filename, data))
        for name, data in added.items():
            out.writestr(name, data)
            records.append(record_line(name, data))
        records.append(f"{record_name},,")
        out.writestr(record_name, "\n".join(records) + "\n")
    temporary.replace(wheel_path)
    return packages


def extend_metadata(metadata, licences, licence_files):
    """License-Expression gains the vendored libraries' licences; each added file is a License-File."""
    head, separator, body = metadata.partition("\n\n")
    lines = head.rstrip("\n").split("\n")
    for index, line in enumerate(lines):
        if line.startswith("License-Expression:"):
            terms = [line.split(":", 1)[1].strip()]
            terms += [licence for licence in dict.fromkeys(licences) if licence not in terms[0]]
            lines[index] = "License-Expression: " + " AND ".join(terms)
    lines += [f"License-File: {name}" for name in licence_files]
    return "\n".join(lines) + "\n" + (separator[1:] + body if separator else "")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    packages = add_licences(Path(sys.argv[1]))
    print("wheel_vendored_licences: " + ", ".join(f"{p} {v}" for p, v in packages))
